# Conversions between the canonical visemes and other viseme sets.
# Azure speech viseme IDs 0-21 (learn.microsoft.com "Get facial position with viseme").
azure:
  to:   {sil: 0, PP: 21, FF: 18, TH: 17, DD: 19, kk: 20, CH: 16, SS: 15, nn: 19, RR: 13,
         aa: 2, E: 4, ih: 6, oh: 8, ou: 7}
  from: {0: sil, 1: aa, 2: aa, 3: oh, 4: E, 5: RR, 6: ih, 7: ou, 8: oh, 9: aa, 10: oh,
         11: aa, 12: kk, 13: RR, 14: nn, 15: SS, 16: CH, 17: TH, 18: FF, 19: DD, 20: kk, 21: PP}
# Rhubarb Lip Sync mouth shapes: A closed (P B M), B clenched teeth (most consonants,
# EE), C open (EH AE), D wide open (AA), E slightly rounded (AO ER), F puckered
# (UW OW W), G upper teeth on lower lip (F V), H tongue up (L), X rest.
rhubarb:
  to:   {sil: X, PP: A, FF: G, TH: B, DD: B, kk: B, CH: B, SS: B, nn: H, RR: E,
         aa: D, E: C, ih: B, oh: E, ou: F}
  from: {A: PP, B: DD, C: E, D: aa, E: oh, F: ou, G: FF, H: nn, X: sil}
# Preston Blair's cartoon mouth chart.
preston_blair:
  to:   {sil: rest, PP: MBP, FF: FV, TH: etc, DD: etc, kk: etc, CH: etc, SS: etc, nn: L,
         RR: etc, aa: AI, E: E, ih: E, oh: O, ou: U}
  from: {rest: sil, MBP: PP, FV: FF, etc: DD, L: nn, AI: aa, E: E, O: oh, U: ou, WQ: ou}
# Amazon Polly viseme speech marks.
polly: {p: PP, t: DD, S: CH, T: TH, f: FF, k: kk, i: ih, r: RR, s: SS, u: ou, "@": E,
        a: aa, e: E, E: E, o: oh, O: oh, sil: sil}
# Last resort for a symbol no table lists: the base letter it is built on (IPA letters
# are Latin or Greek letters modified for place and manner), as spoken in most languages.
letters: {a: aa, b: PP, c: kk, d: DD, e: E, f: FF, g: kk, h: kk, i: ih, j: ih, k: kk,
          l: nn, m: PP, n: nn, o: oh, p: PP, q: kk, r: RR, s: SS, t: DD, u: ou, v: FF,
          w: ou, x: kk, y: ih, z: SS, alpha: aa, beta: ou, gamma: kk, delta: TH, epsilon: E,
          theta: TH, iota: ih, lambda: nn, phi: FF, chi: kk, upsilon: ou, omega: oh,
          bilabial: PP, labiodental: FF, dental: TH, alveolar: DD, postalveolar: CH,
          retroflex: DD, palatal: ih, velar: kk, uvular: kk, pharyngeal: kk, glottal: sil,
          lateral: nn}
