# A real stage: the marker hub on USB, two GigE Vision cameras (Aravis) and two USB cameras
# (V4L2), exposed by a GPIO trigger line. Copy to /etc/toonstage/stage.yaml and adjust.
# Every key, its default and its range: docs/configuration.md. Relative paths resolve against
# this file's folder.
stage:
  name: stage-a

markers:
  backend: usb-hub
  device: ""                 # "VID:PID" or a serial number; empty = the first hub found
  marker_set: marker-sets/cmu-31.yaml
  rate_hz: 120

cameras:
  - name: gige-left
    backend: aravis
    device: "Basler-22345678"    # Aravis device id (arv-tool-0.8 lists them)
    calibration: calib/gige-left.yaml
    width: 1280
    height: 1024
    fps: 30
    pixel_format: gray8
  - name: gige-right
    backend: aravis
    device: "Basler-22345679"
    calibration: calib/gige-right.yaml
    width: 1280
    height: 1024
    fps: 30
    pixel_format: gray8
  - name: usb-front
    backend: v4l2
    device: /dev/video0
    calibration: calib/usb-front.yaml
    width: 640
    height: 480
    fps: 30
    pixel_format: yuyv
  - name: usb-back
    backend: v4l2
    device: /dev/video2
    calibration: calib/usb-back.yaml
    width: 640
    height: 480
    fps: 30
    pixel_format: mjpeg

sync:
  backend: gpiod
  chip: gpiochip0
  line: 17                   # trigger output shared with the cameras' hardware trigger input
  rate_hz: 30

pipeline:
  queue_depth: 8
  max_skew_ms: 10

filter:
  mode: live                 # on set: the shorter lookahead
  sigma_s: 0.04
  amplitude: 1.0

stretch:                     # §3.2 (the defaults, shared with `toonstage stretch`)
  effector_weight: 1.0       # cartoon-filtered end-effector targets
  elongation_gain: 0.03      # elongation along the bone per unit of limb speed, seconds

surface:
  skinning: dqs

appearance:
  beta: 0.4
  mu: 0.6

render:
  width: 1280
  height: 720
  fps: 30
  view: gige-left            # overlay the toon figure on this camera's view

monitor:
  bind: 0.0.0.0              # the stage network; logs a warning because it is wider than loopback
  port: 8080
  token_file: /etc/toonstage/token   # owned by the daemon's user, 0640 group toonstage (or 0600)

osc:
  enabled: true
  host: 192.168.10.20        # the previs machine
  port: 9000

recorder:
  directory: /var/lib/toonstage/takes
  video: avi

daemon:
  log_level: info
