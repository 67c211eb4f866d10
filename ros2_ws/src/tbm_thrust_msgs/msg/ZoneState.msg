# ZoneState: measured state of one thrust zone (a group of thrust cylinders fed by one
# proportional flow control valve, PFCV, and one proportional pressure relief valve, PPRV).
# Published by the plant on /tbm/zone_<i>/state. All fields SI; header.stamp is simulation time.

std_msgs/Header header

uint8 zone_id                 # zone number looking in the tunnelling direction: 0 top, 1 right, 2 bottom, 3 left
float64 pressure              # Pa, pressure in the rodless chamber (P)
float64 speed                 # m/s, cylinder extension speed (v)
float64 stroke                # m, cylinder extension from the retracted end
float64 pfcv_flow             # m^3/s, PFCV output flow into the chamber (q1)
float64 pprv_flow             # m^3/s, flow out through the PPRV relief (q2), 0 while the relief is closed
float64 pprv_pressure         # Pa, PPRV relief pressure setting (P1)
float64 load_force            # N, total external load on the zone (d = friction + a*v + b + disturbance)
float64 pfcv_flow_rate        # m^3/s^2, rate of the PFCV output flow (dq1/dt)
float64 pprv_pressure_rate    # Pa/s, rate of the PPRV relief pressure setting (dP1/dt)
uint32 rejected_commands       # count of non-finite valve commands the plant ignored so far (last valid one held)
