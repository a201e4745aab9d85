"""The messages the CLOVER system speaks: wire protocol codec and the ROS interface contract."""
