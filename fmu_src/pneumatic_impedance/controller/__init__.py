"""The paper's controller: sliding-mode pressure loops inside an impedance loop."""
