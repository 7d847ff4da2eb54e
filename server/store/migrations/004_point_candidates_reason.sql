-- A classified point's candidates and reason get columns of their own (issue 17): they used to
-- be packed into the evidence JSON and unpacked again by every reader. Existing rows move them
-- out of the evidence.
ALTER TABLE points ADD COLUMN candidates TEXT;  -- JSON array: an uncertain point's two regimes, the likelier first
ALTER TABLE points ADD COLUMN reason TEXT;      -- the decision in words, or why it failed
UPDATE points
   SET candidates = json_extract(evidence, '$.candidates'),
       reason = json_extract(evidence, '$.reason'),
       evidence = json_remove(evidence, '$.candidates', '$.reason')
 WHERE evidence IS NOT NULL AND json_valid(evidence);
