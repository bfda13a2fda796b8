# The soft IOC serving the LEBT (esdrl-ioc --config conf/ioc/lebt.yaml), and the PV map plant=epics reads
# (its pvs section). The machine section is the simulation behind the PVs: the in-process LEBT in absolute actions
# with the robustness study's time variation (conf/perturbation/lebt_drift.yaml) running inside the IOC.
pvs:
  prefix: "LEBT:"
  magnets: 22
  setpoints: "Q{i:02d}:SET"        # LEBT:Q01:SET ... LEBT:Q22:SET [T/m]
  readbacks: "Q{i:02d}:RBV"        # the field in force
  setpoint_array: Q:SET_ALL        # all 22 setpoints in one waveform: the client's one put per step (null: 20 puts)
  readback_array: Q:RBV_ALL        # all 22 readbacks in one waveform: one get (null: 22 gets)
  step_array: Q:STEP               # the 22 setpoints and a request number: one put sets them and measures
  readings: DIAG:READINGS          # every reading of a measurement in one waveform, delivered by a monitor
  read_only: [0, 9]                # Q1 and Q10 are driven by the machine (the magnet perturbation): never written
  observation: [DIAG:X, DIAG:Y, DIAG:XP, DIAG:YP]   # envelopes on the 4000-point grid [m, rad]
  objective: DIAG:REWARD           # R = 1/(1 + P), the failure reward when the beam is lost
  status: DIAG:BEAM_STATUS         # 0 = transported; 1 lost, 2 under-resolved waist, 3 numerical
  counter: DIAG:PULSE              # one more per measurement
  trigger: SIM:STEP                # write to take one measurement
  reset: SIM:RESET                 # write to start an episode (a new beam, the nominal setting)
  seed: SIM:SEED                   # the machine's generator (its beams)
  diagnostics:                     # what the supervisors and the graded failure cost read, and the drift for figures
    diag.x_mean: DIAG:XMEAN
    diag.y_mean: DIAG:YMEAN
    diag.fail_z: DIAG:FAIL_Z
    plant.quad_shift: SIM:QUAD_SHIFT
  limits: {low: 0.0, high: 6.0, ramp: null}   # the lattice's gradient limits [T/m]; ramp: max |change| per step
machine:
  plant:
    _target_: esdrl.plants.lebt.env.LEBTEnv
    action_mode: absolute
    initial_condition: random
  transforms:
    magnets:
      _target_: esdrl.transforms.magnet.MagnetPerturbation
      magnets: [0, 9]
      setpoints: [1.21, 3.5]
      nu: 0.06283185307179587
      amplitude_steps: [100, 500]
      amplitude_values: [0.25, 0.75]
    geometric:
      _target_: esdrl.transforms.geometric.GeometricDrift
      magnet: 9
      steps: [100, 200, 300, 400]
      shifts_m: [0.0, 0.15, 0.15, 0.0]
  readback_key: plant.setting
  seed: 0
  lag: 0.0
  noise: 0.0
  period: 0.0
