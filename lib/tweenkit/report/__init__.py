"""Reports built from data (they compute nothing, and import nothing from operations, pipelines,
io or rules): the self-contained HTML page (:mod:`.html`) and its plots (:mod:`.figure`), ``check`` results as
SARIF 2.1.0 (:mod:`.sarif`) and as CI annotations (:mod:`.annotations`), and where a finding
is for them (:mod:`.locations`, :mod:`.json_positions`: a JSON pointer's line in a ``.gltf``)."""
