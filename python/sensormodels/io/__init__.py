"""Readers and writers of the field's file formats: map_server maps, CARMEN logs, ROS bags."""
