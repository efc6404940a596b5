This file is NOT XML (bad-input test): it is plain garbage text.
<robot name="broken"> <link name="a"> <<< unterminated & unbalanced ]]>
{"json": "neither"} 0xDEADBEEF
