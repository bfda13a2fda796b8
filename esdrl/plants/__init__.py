"""Plants: batched TorchRL ``EnvBase`` subclasses (the 1-D time-varying system, the LEBT, FetchPush)."""
