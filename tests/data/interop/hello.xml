<?xml version="1.0" encoding="utf-8"?>
<rhubarbResult>
  <metadata>
    <soundFile>C:\Users\anna\lipsync\hello.wav</soundFile>
    <duration>1.27</duration>
  </metadata>
  <mouthCues>
    <mouthCue start="0.00" end="0.09">X</mouthCue>
    <mouthCue start="0.09" end="0.17">C</mouthCue>
    <mouthCue start="0.17" end="0.31">H</mouthCue>
    <mouthCue start="0.31" end="0.45">E</mouthCue>
    <mouthCue start="0.45" end="0.53">F</mouthCue>
    <mouthCue start="0.53" end="0.67">E</mouthCue>
    <mouthCue start="0.67" end="0.81">H</mouthCue>
    <mouthCue start="0.81" end="0.95">B</mouthCue>
    <mouthCue start="0.95" end="1.27">X</mouthCue>
  </mouthCues>
</rhubarbResult>
