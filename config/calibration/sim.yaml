# The simulated cell's camera calibration: panda_link0 -> <camera>_color_optical_frame, what a real
# cell's hand-eye calibration gives its static_transform_publisher (disco_core/perception/calibration.py
# describes the layout). capture (config/capture.yaml: calibration_file) loads it at start-up and
# ignores any /tf_static that disagrees. These values are sim_bridge's cameras (sim_bridge/cameras.py
# DEFAULT_CAMERAS, as MuJoCo places them); test/test_capture_calibration.py checks they agree.
cameras:
  front:
    parent: panda_link0
    child: front_color_optical_frame
    translation: [1.250000, 0.000000, 0.550000]
    rotation: [-0.62343809, -0.62343809, 0.33365394, 0.33365394]
  left:
    parent: panda_link0
    child: left_color_optical_frame
    translation: [0.550000, 0.800000, 0.550000]
    rotation: [-0.01638947, -0.87441236, 0.48482145, 0.00908721]
  top:
    parent: panda_link0
    child: top_color_optical_frame
    translation: [0.560000, 0.000000, 1.050000]
    rotation: [-0.70697864, -0.70697864, 0.01346138, 0.01346138]
