# Ortur Laser Master 2 (GRBL 1.1 based firmware), 400 x 430 mm working area.
name: ortur-lm2
description: Ortur Laser Master 2 diode laser (GRBL 1.1 firmware), 400 x 430 mm
controller: grbl-1.1
class: diode
bed: { width_mm: 400, height_mm: 430 }
origin: lower-left
baud: 115200
rx_buffer_bytes: 128
s_max: 1000
laser_mode_required: true
power_mode: m4
max_feed_mm_min: 10000
acceleration_mm_s2: 1500
air_assist: { on: M8, off: M9 }
kerf_mm: 0.12
compensates_kerf: false
travel_feed_mm_min: 10000
