"""7Bot arm (serial protocol, CRC16/MODBUS frames) behind the MYOE robot interface."""
