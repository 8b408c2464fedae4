"""disco_ros: the nodes, the middleware runtime, launch and command line of the DISCO cell."""
