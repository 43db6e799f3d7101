"""Examples of using lfd-arena from code of your own."""
