"""Re-export: the zone parameters live in :mod:`tbm_thrust_control.params` (the controllers'
nominal model and the plant's parameters, one definition), so that the controller package
does not depend on the simulator."""

from tbm_thrust_control.params import (  # noqa: F401
    BAR,
    LPM,
    ZoneParams,
    check_period,
    check_ratings,
    overshoot,
)
