"""Built-in policies (MP1) and the shared U-Net policy base the baselines build on."""
