"""python -m fwexp bench — being written."""
def main(cfg):
    print("bench")
