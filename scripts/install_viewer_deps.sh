#!/usr/bin/env bash
# Install what the headless Rerun viewer needs on Debian/Ubuntu: a Vulkan software
# rasteriser (Mesa lavapipe, package mesa-vulkan-drivers). Idempotent: does nothing
# when the lavapipe ICD is already present. Needs root (or sudo) only when installing.
set -euo pipefail

ICD_GLOB="/usr/share/vulkan/icd.d/lvp_icd*.json"

have_icd() {
    compgen -G "$ICD_GLOB" > /dev/null
}

if have_icd; then
    echo "install_viewer_deps: Vulkan ICD present ($(compgen -G "$ICD_GLOB" | head -1)); nothing to do"
    exit 0
fi

if ! command -v apt-get > /dev/null; then
    echo "install_viewer_deps: no apt-get; install Mesa's lavapipe Vulkan driver by hand" >&2
    exit 1
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi

export DEBIAN_FRONTEND=noninteractive
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -q
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q mesa-vulkan-drivers libvulkan1

if ! have_icd; then
    echo "install_viewer_deps: mesa-vulkan-drivers installed but no $ICD_GLOB" >&2
    exit 1
fi
echo "install_viewer_deps: installed $(compgen -G "$ICD_GLOB" | head -1)"
