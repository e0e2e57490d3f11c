# Sculpfun S30 Ultra class diode laser (GRBL 1.1 firmware) with its 600 x 600 mm working area.
# Feeds and acceleration are conservative settings for cutting plywood, not the datasheet maxima.
name: sculpfun-s30-ultra
description: Sculpfun S30 Ultra class diode laser (GRBL 1.1 firmware), 600 x 600 mm
controller: grbl-1.1
class: diode
bed: { width_mm: 600, height_mm: 600 }
origin: lower-left
baud: 115200
rx_buffer_bytes: 128
s_max: 1000
laser_mode_required: true
power_mode: m4
max_feed_mm_min: 10000
acceleration_mm_s2: 1500
air_assist: { on: M8, off: M9 }
kerf_mm: 0.15
compensates_kerf: false
travel_feed_mm_min: 10000
