"""The problem's parts: the plant, the networks, the regions and their labels, the automaton."""
