"""Reports built from data: the self-contained HTML page (:mod:`.html`), ``check`` results as
SARIF 2.1.0 (:mod:`.sarif`) and as CI annotations (:mod:`.annotations`), and where a finding
is for them (:mod:`.locations`, :mod:`.json_positions`: a JSON pointer's line in a ``.gltf``)."""
