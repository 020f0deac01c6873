"""The Rerun viewer at a frame: the URLs and command lines that open a recording there and a served
report's links (links), and the local servers that show a report beside the web viewer (serve)."""
