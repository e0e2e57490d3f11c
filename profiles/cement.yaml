# Cement as cast in the paper (Sec. 9.2).
name: cement
kind: cast
description: cast cement, as in the paper
density_g_cm3: 2.37
