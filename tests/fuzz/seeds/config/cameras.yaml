stage: {name: two}
markers: {backend: c3d-playback, file: take.c3d, rate_hz: 100, loop: false}
cameras:
  - {name: a, backend: aravis, device: Aravis-Fake-1, width: 512, height: 512, fps: 25, triggered: false}
  - {name: b, backend: v4l2, device: /dev/video0, pixel_format: yuyv}
sync: {backend: gpiod, chip: gpiochip0, line: 17, rate_hz: 25}
filter: {mode: live, sigma_s: 0.08, amplitude: 2.5}
render: {toon_map: ["#000000", "#ffffff"], outline: false}
monitor: {bind: 0.0.0.0, port: 8081, max_clients: 4}
recorder: {directory: takes, video: png, flush_interval_ms: 250}
