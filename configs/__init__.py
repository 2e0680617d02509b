"""The shipped configuration files (scenarios, the daemon example): package data of uavarm."""
