"""The DYNAMIXEL XL430-W250 control table (the PincherX-100's servos) and its units.

Addresses and sizes follow the ROBOTIS e-Manual for the XL430-W250-T. EEPROM (below 64) can only
be written with torque off. The XL430 has no current sensor: address 126 is Present Load (0.1 %
units), and there is no current control mode; its modes are velocity, position, extended
position and PWM.
"""

from __future__ import annotations

import math

import numpy as np

MODEL_NUMBER = 1060
# address: (size in bytes, name)
MODEL_NUMBER_ADDR = 0
FIRMWARE_VERSION = 6
ID = 7
BAUD_RATE = 8
RETURN_DELAY_TIME = 9
OPERATING_MODE = 11
PWM_LIMIT = 36
VELOCITY_LIMIT = 44
MAX_POSITION_LIMIT = 48
MIN_POSITION_LIMIT = 52
EEPROM_END = 64
TORQUE_ENABLE = 64
LED = 65
STATUS_RETURN_LEVEL = 68
HARDWARE_ERROR_STATUS = 70
BUS_WATCHDOG = 98
GOAL_PWM = 100
GOAL_VELOCITY = 104
PROFILE_ACCELERATION = 108
PROFILE_VELOCITY = 112
GOAL_POSITION = 116
MOVING = 122
PRESENT_PWM = 124
PRESENT_LOAD = 126
PRESENT_VELOCITY = 128
PRESENT_POSITION = 132
PRESENT_INPUT_VOLTAGE = 144
PRESENT_TEMPERATURE = 146
TABLE_SIZE = 147

# One sync read covers load, velocity and position: 126..135.
STATE_ADDR, STATE_LENGTH = PRESENT_LOAD, 10

MODE_VELOCITY, MODE_POSITION, MODE_EXTENDED_POSITION, MODE_PWM = 1, 3, 4, 16
MODES = {"velocity": MODE_VELOCITY, "position": MODE_POSITION,
         "extended_position": MODE_EXTENDED_POSITION, "pwm": MODE_PWM}

# baud rate register value -> bits per second
BAUD_RATES = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000,
              6: 4_000_000, 7: 4_500_000}

TICKS_PER_TURN = 4096
CENTER_TICK = 2048                    # 0 rad
RAD_PER_TICK = 2 * math.pi / TICKS_PER_TURN
VELOCITY_UNIT = 0.229 * 2 * math.pi / 60   # rad/s per unit (0.229 rev/min)
ACCELERATION_UNIT = 214.577 * 2 * math.pi / 3600  # rad/s^2 per unit (214.577 rev/min^2)
PWM_MAX = 885                          # 100 % duty
LOAD_UNIT = 0.001                      # fraction of the maximum per unit (0.1 %)
NO_LOAD_SPEED = 57 * 2 * math.pi / 60  # rad/s at 12 V (57 rev/min)

# Hardware Error Status bits
ERROR_BITS = {0: "input voltage", 2: "overheating", 3: "motor encoder", 4: "electrical shock",
              5: "overload"}


def rad_to_ticks(rad: np.ndarray | float) -> np.ndarray:
    return np.rint(np.asarray(rad, np.float64) / RAD_PER_TICK + CENTER_TICK).astype(np.int64)


def ticks_to_rad(ticks: np.ndarray | int) -> np.ndarray:
    return (np.asarray(ticks, np.float64) - CENTER_TICK) * RAD_PER_TICK


def signed(value: int, size: int) -> int:
    """A little-endian register value of `size` bytes as a signed integer."""
    bits = 8 * size
    return value - (1 << bits) if value & (1 << (bits - 1)) else value


def hardware_errors(status: int) -> list[str]:
    """Names of the bits set in a Hardware Error Status value."""
    return [name for bit, name in ERROR_BITS.items() if status & (1 << bit)]
