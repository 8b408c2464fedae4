"""The operator console and the Foxglove live view of a running cell (the ``console`` node).

Plain modules, no rclpy, so the node (disco_ros/nodes/console.py) stays thin:

- ``access``: where the console may listen and the token every request must carry off localhost;
- ``bounds``: rate gates and size limits on what is forwarded (drop, never queue);
- ``state``: what the page shows (goal progress per stage, result in words, history, banners),
  versioned so that each browser gets the latest state, never a backlog;
- ``views``: the orchestrator's markers projected onto the three camera images;
- ``http``: the console's HTTP server (page, Server-Sent Events, camera JPEGs, goal and stop);
- ``foxglove_bridge``: the Foxglove WebSocket server (foxglove-sdk) with the cell's topics as
  ROS 2 CDR channels and the goal and stop services.

See docs/console.md.
"""
