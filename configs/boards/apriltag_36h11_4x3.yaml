# The rig calibration board (realdata.calibration.BoardConfig): 4 x 3 AprilTag 36h11 tags.
# Tag area 237.5 x 175 mm; with the white margin (10 mm, 16 mm below for the caption) the page
# is 257.5 x 201 mm:
# print `realdata board --board configs/boards/apriltag_36h11_4x3.yaml --out board.pdf` on A4
# landscape (297 x 210 mm) at 100% / "actual size" (no "fit to page"), then measure a tag:
# its black square must be 50.0 mm. If it is not, put the measured size in tag_size_m (and
# scale tag_spacing_m alike). Glue it flat onto something rigid.
dictionary: DICT_APRILTAG_36h11
cols: 4                  # tags along x (across the page)
rows: 3                  # tags along y (down the page)
tag_size_m: 0.05         # outer black square of one tag, metres
tag_spacing_m: 0.0125    # white gap between tags, metres (2 of the tag's 8 cells)
first_id: 0              # id of the top-left tag; ids run row by row
