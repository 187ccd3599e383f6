//! I2cRig over an exact byte script (embedded-hal-mock): start-up order, vent_all.
