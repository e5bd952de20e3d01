# Visemes and emotions as weights over the ARKit channels (ICT's 53 names: _L/_R for
# Left/Right; a name without a side, such as mouthSmile, sets both sides), and the two
# tongue targets tools/tongue.py adds: tongueOut (ARKit's) and tongueUp (the tip to the ridge).
# The nurbs animator turns the mapper's viseme and emotion weights into ARKit weights
# with this table, for models whose targets are ARKit channels (model: ict). How a
# sound is formed (and which FACS action units an emotion shows) is noted beside each.
# ARKit's mouthClose is defined on top of jawOpen: it closes the lips of an open jaw,
# so a closure pairs it with an equal jawOpen.
visemes:
  sil: {}
  PP: {jawOpen: 0.12, mouthClose: 0.12, mouthPress: 0.35}            # p b m: lips pressed shut
  FF: {mouthRollLower: 0.6, mouthUpperUp: 0.2, jawOpen: 0.05}          # f v: lower lip under the upper teeth
  TH: {jawOpen: 0.16, mouthUpperUp: 0.1, mouthStretch: 0.1, tongueOut: 0.8}  # th: tongue between the teeth
  DD: {jawOpen: 0.2, mouthStretch: 0.15, mouthUpperUp: 0.08, tongueUp: 1.0}  # t d: tongue on the ridge, jaw a little open
  kk: {jawOpen: 0.26, mouthStretch: 0.2}                              # k g: back of the tongue up
  CH: {jawOpen: 0.14, mouthFunnel: 0.55, mouthPucker: 0.15}           # ch j sh: lips pushed out, teeth near
  SS: {jawOpen: 0.06, mouthStretch: 0.35, mouthSmile: 0.15}           # s z: teeth close, lips spread
  nn: {jawOpen: 0.15, mouthUpperUp: 0.1, mouthStretch: 0.1, tongueUp: 0.9}  # n l: like d, softer
  RR: {jawOpen: 0.14, mouthFunnel: 0.3, mouthPucker: 0.35}            # r: lips rounded a little
  aa: {jawOpen: 0.55, mouthLowerDown: 0.25, mouthUpperUp: 0.1}        # a: jaw wide open
  E: {jawOpen: 0.3, mouthStretch: 0.35, mouthSmile: 0.15, mouthLowerDown: 0.2}  # e: open and spread
  ih: {jawOpen: 0.2, mouthSmile: 0.3, mouthStretch: 0.2}              # i: spread, jaw nearly shut
  oh: {jawOpen: 0.38, mouthFunnel: 0.75, mouthPucker: 0.25}           # o: round and open
  ou: {jawOpen: 0.12, mouthPucker: 1.0, mouthFunnel: 0.45}            # u w: small round lips pushed out
emotions:
  joy: {mouthSmile: 0.8, cheekSquint: 0.6, eyeSquint: 0.3}            # AU6 + AU12
  sadness: {browInnerUp: 0.95, mouthFrown: 0.75, mouthShrugLower: 0.3, browDown: 0.12}  # AU1 + AU4 + AU15 + AU17
  anger: {browDown: 0.9, eyeSquint: 0.4, noseSneer: 0.3, mouthPress: 0.45, eyeWide: 0.15}  # AU4 + AU5 + AU7 + AU23
  fear: {browInnerUp: 0.8, browOuterUp: 0.35, eyeWide: 0.8, mouthStretch: 0.6, jawOpen: 0.12}  # AU1 + AU2 + AU4 + AU5 + AU20 + AU26
  disgust: {noseSneer: 0.8, mouthUpperUp: 0.5, browDown: 0.35, mouthFrown: 0.2}  # AU9 + AU10 + AU15
  surprise: {browInnerUp: 0.8, browOuterUp: 0.9, eyeWide: 0.8, jawOpen: 0.35}  # AU1 + AU2 + AU5 + AU26
closures: [PP, FF]  # these hold the lips and jaw: emotions' mouth and jaw channels yield to them
