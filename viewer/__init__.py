"""meshcat viewer of the R4 (installed as ``r4pin.viewer``; lives in the repository's viewer/ folder)."""
