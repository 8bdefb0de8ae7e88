"""Robot-file texts shared by the reliability tests."""

# one revolute link whose mass is NaN
BAD_ROBOT = """name = "bad"
convention = "standard"
[[links]]
joint = "revolute"
dh = { a = 1.0, alpha = 0.0, d = 0.0, theta = 0.0 }
mass = nan
com = [0.0, 0.0, 0.0]
inertia = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
"""
