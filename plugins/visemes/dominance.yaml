# Cohen-Massaro dominance per viseme: D = magnitude * exp(-theta * d^exponent), d the
# distance (s) before or after the segment. theta comes from the profile's
# `anticipation` (before) and `release` (after) widths, where D falls to 5%; `before`
# and `after` multiply those rates (larger: the shape spreads less to its neighbours).
# Lips that must close or touch the teeth dominate; tongue-only shapes (kk, DD, nn)
# take their neighbours' mouth, as in real speech.
default: {magnitude: 0.6, before: 1.0, after: 1.0, exponent: 1.0}
visemes:
  sil: {magnitude: 0.5}
  PP: {magnitude: 1.0, before: 1.5, after: 1.5, exponent: 1.5}
  FF: {magnitude: 1.0, before: 1.5, after: 1.5, exponent: 1.5}
  TH: {magnitude: 0.7}
  DD: {magnitude: 0.45}
  kk: {magnitude: 0.35}
  CH: {magnitude: 0.8}
  SS: {magnitude: 0.6}
  nn: {magnitude: 0.45}
  RR: {magnitude: 0.6}
  aa: {magnitude: 0.6}
  E: {magnitude: 0.55}
  ih: {magnitude: 0.55}
  oh: {magnitude: 0.7}
  ou: {magnitude: 0.8}
