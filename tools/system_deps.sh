#!/usr/bin/env bash
# Installs the system packages Mimika's tests and live playback use, where they are missing.
# Rendering itself needs only Mesa's EGL (present on most desktops); the rest is for the tests:
# ffmpeg (decoding check), PulseAudio (audio tests), Xvfb (window tests), libespeak-ng1 (pyttsx3),
# Chromium and its WebDriver, and Firefox (the web page tests, plugins/web).
set -euo pipefail
packages=(libegl1 libgl1-mesa-dri libportaudio2 libespeak-ng1 ffmpeg pulseaudio pulseaudio-utils
          libasound2-plugins xvfb chromium chromium-driver firefox-esr)
missing=()
for pkg in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
  echo "installing system packages: ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
elif command -v sudo >/dev/null && command -v apt-get >/dev/null && sudo -n true 2>/dev/null; then
  sudo apt-get update -qq
  sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "note: missing system packages (tests that need them will skip): ${missing[*]}" >&2
fi
