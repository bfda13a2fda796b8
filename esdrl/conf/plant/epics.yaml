# A machine over EPICS Channel Access (esdrl.plants.epics.env.EPICSEnv): one machine, the PVs of a PV map
# (conf/ioc/lebt.yaml: the soft IOC esdrl-ioc serves the same names). docs/driving_a_machine.md.
defaults:
  - epics_schema
  - _self_
_target_: esdrl.plants.epics.env.EPICSEnv
pv_map: conf/ioc/lebt.yaml   # a PV-map file (an IOC config's pvs section) or an inline mapping
prefix: null                 # replaces the map's prefix (several IOCs side by side)
address_list: null           # [127.0.0.1:5064]: only these hosts (EPICS_CA_AUTO_ADDR_LIST=NO); null: the environment's
server_port: null            # EPICS_CA_SERVER_PORT; null: the environment's (5064)
action_mode: relative        # Q(t+1) = Q(0) + u, Q(0) read from the machine at reset; absolute: setpoints
relative_range: 1.0
reference: readback          # Q(0) from the readbacks (the field in force) or the setpoints
connect_timeout: 5.0         # s to find and connect every PV
io_timeout: 2.0              # s for one batch of puts or gets, or one measurement
reconnect_timeout: 30.0      # s to wait for a lost machine (holding the last good setting) before stopping
on_disconnect: wait          # wait (then resume) | raise (stop at once)
step_period: 0.0             # s, the least time between two control steps
failure_objective: -1.0      # the objective of a failed or faulty step
readback_tolerance: null     # T/m; a readback this far from its setpoint for stuck_steps steps: stuck, hold
stuck_steps: 3
max_steps: null
