def plot(*a, **k): raise NotImplementedError
