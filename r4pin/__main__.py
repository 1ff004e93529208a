from .cli import entry

if __name__ == "__main__":  # python -m r4pin (importing the module runs nothing)
    entry()
