"""The MYOE algorithm in plain torch/numpy: no ROS import anywhere below this package."""
