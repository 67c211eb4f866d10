# ControllerState: internal state of a controller, for analysis. Published on
# /tbm/zone_<i>/controller_state by a zone controller and on /tbm/attitude/controller_state by
# the attitude controller. header.stamp is simulation time.

std_msgs/Header header

uint8 zone_id                 # zone number (0 top, 1 right, 2 bottom, 3 left), 255 for the attitude controller
string controller             # controller name as in the controller registry (e.g. "asmc", "pid")
float64[] sliding_surface     # sliding surface values s (units and order defined by the controller; empty if none)
float64[] estimates           # adaptive parameter / disturbance estimates (units and order defined by the controller)
bool saturated                # true if any output of the controller was clipped to its limits this step
uint32 rejected_inputs        # count of non-finite set points / measurements ignored so far (last valid one held)

# zone_id value used by the attitude controller.
uint8 ATTITUDE_CONTROLLER=255
