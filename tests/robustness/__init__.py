"""Tests of the robustness kernels."""
