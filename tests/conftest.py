import os

# Windows (render_mode="human") open on SDL's dummy driver: no display is needed.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
