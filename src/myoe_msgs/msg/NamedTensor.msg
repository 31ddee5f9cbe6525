# One tensor as raw little-endian bytes, C order. Never pickled: any node on the domain can
# publish, so tensors carry only data that is checked against an expected schema.

string name                       # e.g. "state", "image/corner", "action", "reward"
string dtype                      # numpy dtype name: float32, float16, uint8, bool, int64, ...
uint32[] shape                    # dimensions; prod(shape) * itemsize == len(data)
uint8[] data                      # raw bytes
