# One sample of the two strain gauges and the beak's joint angles (SI units).
# header.stamp: host (receive) time for live recordings, the sample time t otherwise.
# header.frame_id: beak_base.
std_msgs/Header header
float64 t        # sample time [s]: the recording's time axis (board clock for live data)
float64 gamma1   # bending moment at the base gauge, x1 [N*m]
float64 gamma2   # bending moment at the second gauge, x2 [N*m]
float64 theta_m  # beak opening angle from the motor encoder [rad]
float64 theta_l  # lower mandible angle from the horizontal, nose-up positive [rad]
