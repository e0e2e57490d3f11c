# The paper's printing material (Objet Eden250 transparent photopolymer, 1.18-1.19 g/cm3).
name: photopolymer
kind: print
description: Objet transparent photopolymer (paper Sec. 6)
density_g_cm3: 1.185
