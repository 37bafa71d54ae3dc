"""What keeps the vehicle safe: arming checks, the fence, the failsafes and the vehicle's reactions."""
