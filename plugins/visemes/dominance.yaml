# Cohen-Massaro dominance per viseme: D = magnitude * exp(-theta * d^exponent), d the
# distance (s) before or after the segment. theta comes from the profile's
# `anticipation` (before) and `release` (after) widths, where D falls to 5%; `before`
# and `after` multiply those rates (larger: the shape spreads less to its neighbours).
# Lips that must close or touch the teeth dominate; tongue-only shapes (kk, DD, nn)
# spread less to their neighbours' mouth.
#
# deformability (0..1): how far the neighbours may pull a viseme from its target. At the
# centre of its segment a viseme keeps at least 1 - deformability of its weight, so no
# phoneme's shape is lost however short (coarticulation blends shapes, never deletes
# them). PP and FF are not deformable: they reach the mapper's `closure` over at least
# its `closure_time`.
#
# quiet, loud: the least and most the voice's level scales the viseme (the mapper's
# `loudness`): open vowels open wider when the voice is loud, less when it is soft;
# closures and consonants keep their shape (1, 1).
default: {magnitude: 0.6, before: 1.0, after: 1.0, exponent: 1.0, deformability: 0.4, quiet: 1.0, loud: 1.0}
visemes:
  sil: {magnitude: 0.5, deformability: 1.0}
  PP: {magnitude: 1.0, before: 1.5, after: 1.5, exponent: 1.5, deformability: 0.0}
  FF: {magnitude: 1.0, before: 1.5, after: 1.5, exponent: 1.5, deformability: 0.0}
  TH: {magnitude: 0.7, deformability: 0.35}
  DD: {magnitude: 0.45, deformability: 0.4, lead: 0.015}
  kk: {magnitude: 0.35, deformability: 0.4}
  CH: {magnitude: 0.8, deformability: 0.3}
  SS: {magnitude: 0.6, deformability: 0.35}
  nn: {magnitude: 0.45, deformability: 0.4}
  RR: {magnitude: 0.6, deformability: 0.35}
  aa: {magnitude: 0.6, deformability: 0.35, quiet: 0.5, loud: 1.6}
  E: {magnitude: 0.55, deformability: 0.35, quiet: 0.6, loud: 1.5}
  ih: {magnitude: 0.55, deformability: 0.35, quiet: 0.7, loud: 1.4}
  oh: {magnitude: 0.7, deformability: 0.3, quiet: 0.6, loud: 1.5}
  ou: {magnitude: 0.8, deformability: 0.25, quiet: 0.75, loud: 1.4}

# The documented exceptions to "every phoneme shows": phonemes phonetics gives their
# neighbours' shape. /h/ is breath through the mouth of the next vowel; a schwa between
# two consonants ("picked a peck") is too short and lax to shape the lips. The mapper
# scales their dominance down and sets them no floor (a schwa only between consonants).
transparent:
  h: {espeak: [h], ipa: [h, ɦ], arpabet: [HH], xsampa: [h, h\]}
  schwa:
    espeak: ["@", "@-", "@2", "@5", "@#", "#@", "a#", "I#"]
    ipa: [ə, ɐ, ᵻ]
    arpabet: [AH0, AX]
    xsampa: ["@", "6"]

# Stops and affricates: espeak's event for one marks its release, and the closure before
# it is the quiet end of the phoneme before. The mapper starts a stop's shape where the
# heard audio falls quiet, against the loudest of the phoneme before, before its event
# (at most 60 ms early; not into a pause, whose silence says nothing of where the closure
# starts). espeak's dental (t[, Ukrainian) and palatalized (t;, Russian) stops count.
stops:
  espeak: [p, b, t, d, k, g, t2, d2, t#, "t[", "d[", "t;", "d;", "k;", "g;", tS, dZ, ts, dz, pF, "c", J]
  ipa: [p, b, t, d, k, g, c, ɟ, q, ɢ, ʔ, tʃ, dʒ, ʧ, ʤ, ts, dz]
  arpabet: [P, B, T, D, K, G, CH, JH]
  xsampa: [p, b, t, d, k, g, c, J\, q, tS, dZ]
