"""The pneumatic plant: cylinder, two 3-way valves, friction, end stops, wall, sensors."""
