# Wall time spent in one stage of a language goal.
string stage                # "capture" | "reason" | "sample" | "select" | "execute"
float64 seconds
