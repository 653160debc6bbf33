# Quick start: `make demo` (set-up, then the main job) and `make test` (set-up, then pytest).
SHELL := /bin/bash
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Debian libraries that the wheels load: Mitsuba's llvm variants need LLVM >= 16 (the base
# image's LLVM 15 aborts the interpreter), Open3D needs libusb to import.
DEBS := libllvm19 libusb-1.0-0
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
# PyTorch build: by default the CPU wheel that lies on the development machine's disk (about
# 1 GB installed, where the CUDA build takes 5.5 GB with its CUDA libraries; CI machines
# have run out of disk on it). On a GPU machine: `make setup TORCH=torch==2.14.1` (CUDA 13).
# torchvision is not needed (model/network/backbones.py).
TORCH ?= torch==2.13.0

.PHONY: setup demo test lint clean-demo

setup: $(STAMP)

$(STAMP): pyproject.toml Makefile
	@missing=""; for p in $(DEBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q $(TORCH)
	$(BIN)/pip install -q -e '.[dev,fast-raycast,export]'
	$(BIN)/pip install -q -e '.[bag]' || echo "pyrealsense2 did not install: realdata import --layout bag is disabled"
	touch $(STAMP)

# The main job on the embedded default: render heaps of metal parts, train (with online
# re-degradation, 4 minutes of training time), evaluate -> runs/demo/report.md. Each step
# resumes: a rerun skips finished scenes and continues training from its checkpoint. 16 scenes
# (13 to train on, 3 held out): online re-degradation draws a fresh artifact sample of every
# frame at every step, so more renders buy little in 4 minutes.
DEMO_SCENES ?= 16
demo: $(STAMP)
	$(BIN)/synth render --config configs/synth/pile.yaml --out runs/demo/data --scenes $(DEMO_SCENES) --seed 0 --workers 2
	$(BIN)/model train --config configs/train/demo.yaml --data runs/demo/data --out runs/demo/train
	$(BIN)/model evaluate --checkpoint runs/demo/train/checkpoints/last.pt --data runs/demo/data --split val --out runs/demo

test: $(STAMP)
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

clean-demo:
	rm -rf runs/demo
