raise ImportError("this plug-in needs a package that is not installed")
