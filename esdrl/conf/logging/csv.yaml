defaults:
  - logging_schema
  - _self_
backend: csv
