%YAML:1.0
---
# EXAMPLE calibration for config/stage-example.yaml: plausible intrinsics for a 640x480 camera
# with a 45 degree vertical field of view, placed 4.0 m from the stage
# centre at 1.6 m height, looking at the performer's chest. It is not a measurement:
# replace it with the output of `toonstage calibrate` for the real camera (and its pose).
name: usb-back
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 579.411255, 0, 319.5, 0, 579.411255, 239.5, 0, 0, 1 ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0, 0, 0, 0, 0 ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ -1, 0, 0, 0, -0.988936353, -0.148340453, 0, -0.148340453, 0.988936353 ]
t: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0, 0.988936353, 4.19309014 ]
