"""A run's Rerun recording, written and read back: the layout as plain names (layout, no Rerun import), the
viewer blueprint, the writer with its buffered columns, encoded images, compact data (compact), cue
pictures (cue_pictures, picture_writer), track lives and its file sink, the reader with its chunk tables
and recorded types, the side-by-side recording of several runs, and the frame views the report takes its
pictures from."""
