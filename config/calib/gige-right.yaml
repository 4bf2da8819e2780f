%YAML:1.0
---
# EXAMPLE calibration for config/stage-example.yaml: plausible intrinsics for a 1280x1024 camera
# with a 40 degree vertical field of view, placed 4.0 m from the stage
# centre at 2.2 m height, looking at the performer's chest. It is not a measurement:
# replace it with the output of `toonstage calibrate` for the real camera (and its pose).
name: gige-right
image_width: 1280
image_height: 1024
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1406.70844, 0, 639.5, 0, 1406.70844, 511.5, 0, 0, 1 ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0, 0, 0, 0, 0 ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 0.707106781, 0, -0.707106781, 0.203185638, -0.957826285, 0.203185638, -0.677285461, -0.287347886, -0.677285461 ]
t: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0, 0.957826285, 4.46347049 ]
