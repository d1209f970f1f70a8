# semnav robot config: a Pioneer-3DX driven over its serial port, with a RealSense D435i
# on a mast, a USB microphone and the laptop's speaker (the paper's setup, §V).
# Check it with:  semnav doctor --robot robot.yaml
# Run with:       semnav run trees/mission.yaml --robot robot.yaml
kind: pioneer3dx
name: pioneer-1

serial:
  port: /dev/ttyUSB0          # or socket://localhost:8101 (MobileSim), or the fake: semnav robot fake-pioneer
  baud: 9600                  # ARCOS default
  sync_timeout_s: 0.5
  handshake_attempts: 4

limits:                       # every command is clamped to these (paper §V)
  max_v_mps: 0.35
  max_w_radps: 1.0
  max_acc_mps2: 0.5
  max_acc_radps2: 1.5

footprint:
  radius_m: 0.26              # circle around the 0.455 x 0.381 m body
  axle_track_m: 0.33

safety:
  command_timeout_s: 0.5      # stop when the tree sends nothing for this long
  sip_timeout_s: 0.5          # stop when the controller's 10 Hz SIP stream goes quiet
  link_timeout_s: 2.0         # ... and treat the link as lost after this long
  pulse_interval_s: 0.5       # keep-alive (the controller's own watchdog is 2 s)
  min_battery_v: 11.0
  stop_on_stall: true
  stop_on_bumper: true
  guard:                      # depth-based forward guard
    enabled: true
    stop_distance_m: 0.40     # no forward motion while something is closer than this ahead
    margin_m: 0.05            # corridor half-width = footprint radius + margin
    min_height_m: 0.05        # ignore the floor ...
    max_height_m: 1.20        # ... and anything above the robot
    max_frame_age_s: 1.0
    block_when_blind: true    # no depth for max_frame_age_s: no forward motion either
  reconnect:
    initial_s: 0.5
    max_s: 8.0
    max_attempts: 0           # 0: keep trying

camera:
  enabled: true
  serial: null                # null: the only D435i connected; else e.g. "123622270136"
  width: 640
  height: 480
  fps: 30
  playback: null              # a recording to use instead of the camera (offline runs)
  record: null                # write the live session to this file (.db3 with librealsense >= 2.58)
  mount:                      # camera body (x forward, y left, z up) in base_link
    x_m: 0.12
    y_m: 0.0
    z_m: 0.75
    roll_rad: 0.0
    pitch_rad: 0.26           # tilted 15 degrees down
    yaw_rad: 0.0

audio:
  microphone:
    device: null              # null: the default input; or an index, or part of a name ("USB")
    sample_rate_hz: 16000
    block_ms: 30
  speaker:
    engine: pyttsx3           # or "log" for a robot without a speaker
    voice: null
    rate_wpm: 170
    volume: 1.0

perception:
  detector: centernet         # COCO-pretrained (shipped); or nanodet, centernet-sim, yoloseg, or a path to an .onnx
