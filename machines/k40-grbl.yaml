# A K40-class 40 W CO2 laser refitted with a GRBL 1.1 board; homes to the back-left corner.
name: k40-grbl
description: K40-class 40 W CO2 laser with a GRBL 1.1 board, 300 x 200 mm
controller: grbl-1.1
class: co2
bed: { width_mm: 300, height_mm: 200 }
origin: upper-left
baud: 115200
rx_buffer_bytes: 128
s_max: 1000
laser_mode_required: true
power_mode: m4
max_feed_mm_min: 24000
acceleration_mm_s2: 3000
air_assist: { on: M8, off: M9 }
kerf_mm: 0.2
compensates_kerf: false
travel_feed_mm_min: 24000
