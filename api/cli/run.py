def register(subs):  # placeholder replaced below
    pass
