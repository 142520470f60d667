"""Tools that refit the project's committed coefficients (muscle paths, the lab's kinematics); not run by the reproduction."""
