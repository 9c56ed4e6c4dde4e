"""One file per controller (the table of names is :data:`wmrsim.control.CONTROLLERS`)."""
