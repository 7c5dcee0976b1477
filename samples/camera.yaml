camera:
  width: 1280
  height: 720
  focal_px: 1100.0            # fx = fy, pixels
  principal: [640.0, 360.0]   # cx, cy, pixels
  position: [0.0, 1.4, 6.0]   # camera centre, world metres, y up
  look_at: [0.0, 0.9, 0.0]    # forward axis from position to look_at; world up +y; image x right, image y down
walk:                          # optional
  origin: [-3.0, 0.0, 0.0]     # ground point where position q0 = 0
  direction: [1.0, 0.0, 0.0]   # unit vector on the ground along the walk
subject:                       # optional
  height_m: 1.75
fps: 25
