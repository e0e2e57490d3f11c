# A generic GRBL 1.1 diode laser with a 400 x 400 mm bed (most open-frame 5-20 W diode kits).
name: generic-grbl-diode
description: Generic GRBL 1.1 diode laser, 400 x 400 mm
controller: grbl-1.1
class: diode
bed: { width_mm: 400, height_mm: 400 }
origin: lower-left
baud: 115200
rx_buffer_bytes: 128
s_max: 1000
laser_mode_required: true
power_mode: m4
max_feed_mm_min: 6000
acceleration_mm_s2: 1000
air_assist: { on: M8, off: M9 }
kerf_mm: 0.15
compensates_kerf: false
travel_feed_mm_min: 6000
